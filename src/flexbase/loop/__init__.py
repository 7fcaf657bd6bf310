"""The closed loop: scenarios, the sampled controller around a plant, and its result."""
