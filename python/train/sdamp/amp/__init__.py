"""State-dependent AMP on rsl-rl-lib 5.5.1: the gravity gate, D_rec and D_loco, replay buffers,
the ``AmpPPO`` algorithm and the ``AmpRunner`` training loop (see docs/training.md)."""
