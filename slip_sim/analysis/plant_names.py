"""The names of the sim-to-sim plants (:mod:`slip_sim.analysis.sim2sim`), importable without MuJoCo: what
``slip-tune --plant`` and ``slip-analyze sim2sim --plants`` accept."""

from __future__ import annotations

from slip_sim.plants.mujoco.params import CONTACT_MODES

PROJECT = "project"
#: the plants compared: the project's tick plant, then MuJoCo in each contact mode
PLANTS = (PROJECT, *(f"mujoco {mode}" for mode in CONTACT_MODES[::-1]))
