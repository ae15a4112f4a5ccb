"""slamsim: a discrete-event network-and-SLAM simulator for cloud-edge multi-agent visual SLAM."""

__version__ = "0.1.0"
