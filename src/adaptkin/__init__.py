"""adaptkin: online identification of robot-arm geometry from URDF."""

__version__ = "0.1.0"
