"""The physics of HOIC (Sec. 3.1 imitation, 3.2 surface contact model): the hand + object + table scene
(``scene``), the batched MuJoCo imitation environment (``env`` on ``batch``) with its state and action
(``observation``: Eq. 2, 3) and the base object controller the compensation is a residual on
(``object_controller``), the surface contact model and its QP (``contact_model``,
``contact_geometry``, ``qp``: Eq. 10-13), the mimic and physics rewards (``rewards``: Eq. 4-9, 14;
``env_rewards`` wires the simulator into them) and the learner's adapters (``vec_env``)."""
