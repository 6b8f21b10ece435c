"""The model of the vehicle shared by every package: rotations, parameters, the mixer."""
