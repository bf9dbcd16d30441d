"""The biped in MuJoCo (docs/sim2sim.md): the MJCF generated from a biped configuration (:mod:`.mjcf`), the
tick plant (:mod:`.plant`) and the ``mujoco:`` configuration section (:mod:`.params`, importable without
MuJoCo)."""
