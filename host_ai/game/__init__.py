"""The game-state layer: the referee's commands and the rules' numbers as constraints on the team."""
