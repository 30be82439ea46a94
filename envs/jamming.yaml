# Conda environment used by `snakemake --sdm conda` (every rule names it).
# Versions match envs/requirements.txt; the package itself is installed from the checkout.
name: jamming
channels:
  - conda-forge
  - nodefaults
dependencies:
  - python=3.11
  - numpy=2.4.6
  - scipy=1.17.1
  - numba=0.68.1
  - h5py=3.16.0
  - pandas=3.1.1
  - matplotlib-base=3.11.2
  - jsonschema=4.26.0
  - pyyaml=6.0.3
  - pip
  - pip:
      - -e ../
