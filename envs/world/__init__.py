"""The simulated truth: pipe and scene, the renderer and its raster kernels, the calibration
target's image, the lunette, scenarios and faults, fast sensing's projection, and the
:class:`~pipealign.envs.world.world.World` that steps them. May import ``sensing`` (the camera
model) and ``rig`` (the lunette's parameters), never the env or the controllers."""
