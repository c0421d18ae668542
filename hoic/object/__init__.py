"""Object model (Sec. 4.1): the canonical mesh fused from every capture's tracking (registration, TSDF
fusion, clean-up) and the kinematic object poses in its frame (``canonical``); CoACD collision parts,
mass properties and the object MJCF of any mesh (``model``); a mesh's rotation symmetries to a
tolerance (``symmetry``)."""
