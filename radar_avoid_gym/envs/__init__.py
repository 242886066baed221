"""Environments: the batched core and the env classes on top of it."""
