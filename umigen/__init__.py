"""UMIGen's algorithms, usable without Prefect: geometry, readers, calibration, generation, policies, sim."""

__version__ = "0.1.0"
