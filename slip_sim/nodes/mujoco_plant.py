"""``slip-mujoco-plant``: the biped in MuJoCo as a ros2_control robot (docs/sim2sim.md).

It is ``slip-sim`` with ``interface: hardware`` (:class:`slip_sim.nodes.simulator.SimulatorNode`: the same
node name, parameters, services and topics) with MuJoCo as the physics: per tick it publishes ``/clock``
and the hardware topics of docs/hardware.md (``/joint_states``, ``/imu/data``, ``/left_foot/wrench``,
``/right_foot/wrench``) from MuJoCo's own sensors (ideal: no noise, bias or latency), takes
``/effort_controller/commands`` (lockstep: one command per control period; ``mode:=real_time``: paced to
the wall clock, holding the newest), and puts MuJoCo's state and gait events under ``/slip/truth/``.
``/slip/pause``, ``/slip/reset`` and ``/slip/perturb`` work as on ``slip-sim`` (a ground step is refused:
MuJoCo's ground is flat). The configuration's ``mujoco`` section sets the engine (contact mode, foot,
friction, substep, torque limit); it must have ``interface: hardware``."""

from __future__ import annotations

import sys
from collections.abc import Sequence

from slip_control.runtime.switching import SwitchError
from slip_sim.config import ConfigError, ModelConfig
from slip_sim.nodes.sim_common import destroy_switcher, spin_simulator
from slip_sim.nodes.simulator import SimulatorNode
from slip_sim.plants.mujoco.plant import MujocoBipedPlant
from slip_sim.shared.node_main import run_node
from slip_sim.shared.params import ParameterError
from slip_sim.shared.signals import BipedReadings


class MujocoSensors:
    """MuJoCo's sensors where the simulator reads its sensor models: the readings of the plant's state now
    (the state the simulator passes is the plant's own)."""

    def __init__(self, plant: MujocoBipedPlant) -> None:
        self.plant = plant

    def read(self, tick: int, *state: object) -> BipedReadings:
        return self.plant.readings()


class MujocoPlantNode(SimulatorNode):
    """The simulator node in hardware mode with the MuJoCo plant as its physics."""

    def _load_config(self, required: str, models: tuple[str, ...], runs: str) -> ModelConfig:
        config = super()._load_config(required, models, runs)
        if config.interface != "hardware":
            raise ConfigError(f"{config.source}: interface: {config.interface}; the MuJoCo plant speaks the hardware "
                              "topics of docs/hardware.md (use interface: hardware, e.g. config/biped_hardware.yaml)")
        return config

    def _start_plant(self) -> None:
        super()._start_plant()
        try:
            self.plant = MujocoBipedPlant(self.biped, self.initial_section, self.period, self.config.mujoco)
        except ParameterError as exc:  # the substep does not divide this control_period
            raise ConfigError(f"{self.config.source} [mujoco]: {exc}") from None
        self.sensors = MujocoSensors(self.plant)  # type: ignore[assignment]


def main(argv: Sequence[str] | None = None) -> int:
    return run_node("slip-mujoco-plant", MujocoPlantNode, spin_simulator, (ConfigError, SwitchError), argv,
                    destroy_switcher)


if __name__ == "__main__":
    sys.exit(main())
