"""Learning the imitation policy (Sec. 3.1, 4.1): the reference dataset of tracked clips
(``dataset``) and PPO with rsl-rl's runner on the MuJoCo imitation environment (``train``)."""
