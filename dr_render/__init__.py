"""dr-render: Dynamic-Replica-style synthetic stereo video with exact ground truth."""

__version__ = "0.1.0"
