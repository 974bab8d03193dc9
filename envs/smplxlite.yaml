# Conda environment of every rule for `--sdm conda` on clusters; same pins as requirements.txt. It holds the
# dependencies only: Snakemake creates it from a copy under .snakemake/conda/, where a relative path to this
# repository would point elsewhere, so jobs import the project's library through the PYTHONPATH that
# workflow/rules/common.smk sets to the folder the workflow was parsed with.
name: smplxlite
channels:
  - conda-forge
dependencies:
  - python=3.11
  - pip
  - libusb
  - pip:
      - torch==2.13.0
      - numpy==2.4.6
      - scipy==1.17.1
      - pandas==3.1.2
      - pyyaml==6.0.4
      - jsonschema==4.26.0
      - open3d-cpu==0.20.0
      - plyfile==1.1.5
      - opencv-contrib-python-headless==5.0.0.93
      - openimageio==3.2.2.0
      - anny==0.6.2
      - pymeshlab==2025.7.post1
      - onnxruntime==1.31.1
      - tqdm==4.70.1
      - cholespy==2.2.0
      - xatlas==0.0.11
      - pytorch-msssim==1.0.0
      - pillow==13.0.0
      - matplotlib==3.11.2
