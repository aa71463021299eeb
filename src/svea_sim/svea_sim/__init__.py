"""svea simulator: the flexible-joint plant (3)-(5), the offline closed-loop simulator and the paper's scenarios."""

__version__ = "0.1.0"
