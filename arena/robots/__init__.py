"""Robot connectivity: wire protocol, gateway with dynamic ports, per-robot links, UDP poses."""
