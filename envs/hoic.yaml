# Conda environment for `snakemake --use-conda` users. Same pins as pyproject.toml
# (tests/test_packaging.py checks that the two agree).
name: hoic
channels:
  - conda-forge
dependencies:
  - python=3.11
  - pip
  - pip:
      - numpy>=2.0,<3
      - scipy>=1.13
      - numba==0.68.0
      - pyyaml>=6.0
      - jsonschema>=4.20
      - tqdm>=4.66
      - matplotlib>=3.8
      - mujoco==4.0.1
      - torch==2.13.0
      - open3d==0.19.0
      - rsl-rl-lib==5.5.1
      - snakemake==9.27.1
      - snakemake-executor-plugin-slurm==2.8.0
      - snakemake-executor-plugin-cluster-generic==1.0.9
      - coacd==1.0.14
      - osqp==1.1.3
      - rerun-sdk==0.41.0
      - gymnasium==1.4.0
      - trimesh>=4.4
      - opencv-python-headless>=4.10
      - tensorboard>=2.16
      - onnx>=1.16
