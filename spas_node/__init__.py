"""Node plumbing shared by every spas node process — the control nodes (spas_control.nodes) and
the simulator's bridge (spas_sim.bridge_node): `runtime` (declared parameters, the main loop)."""
