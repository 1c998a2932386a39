"""Software in the loop: firmware + high-fidelity plant on a (virtual) CAN bus."""
