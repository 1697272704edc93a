"""The closed loop: Monte Carlo of the attacked loop and its exact moment recursions."""
