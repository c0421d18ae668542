"""Fixtures for tests and benchmarks that must run before any capture exists: a scripted reference clip
of the demo box (``demo``) and RGBD renders of the capsule hand and an object through a pinhole camera
(``render``). Not used by any pipeline stage."""
