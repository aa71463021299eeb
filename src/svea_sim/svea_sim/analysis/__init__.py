"""Analysis of recorded runs (MCAP): what the paper asks of a run -- torque tracking,
the realised impedance against the ideal one, the bounces after a collision,
energy at the interaction port, saturation and loop timing -- plus replay of the
recorded scenario through another law or other gains."""
