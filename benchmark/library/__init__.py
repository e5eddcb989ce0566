"""The instance library: file readers and validation, the generator, certificates, best known values."""
