"""Policies for the ramp-merge AVs: reference policies now, PPO training later."""
