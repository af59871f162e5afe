"""Episodic learning around the controller stack and the world.

The trainer, run folders and checkpoints of the paper's Section IV training loop, and
the studies over perturbed worlds (``studies``).
"""
