"""The methods compared on the simulator (DESIGN §5)."""
