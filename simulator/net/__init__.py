"""SimPy link models and the upload-ACK-release protocol; moves opaque messages of a given size."""
