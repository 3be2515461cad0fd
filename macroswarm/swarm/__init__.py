"""MacroSwarm blocks: movement, flocking, leader-based, team, pattern, planning, consensus."""
