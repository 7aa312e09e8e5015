"""Hybrid testing (docs/hybrid.md): the building numerical, one bearing on the rig, the loop on
top of protocol playback, and its integration scheme."""
