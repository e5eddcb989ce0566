"""The instance library: file readers and validation, the seeded generator, certificates, best known values."""
