"""plant: the physics of the geared rotor and the absorber (never imports avc)."""
