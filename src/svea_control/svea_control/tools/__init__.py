"""Layer 4: tools around the node graph (scenario driver, ...)."""
