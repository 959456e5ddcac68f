"""distinct: unsupervised detection of distinctive regions on 3D shapes."""

__version__ = "0.1.0"
