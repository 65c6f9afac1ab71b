"""Simulation: scenarios (reference signals), runs of one gain set or a batch of them, their
results, costs and figures.

`rotortune.sim.run` (`simulate`, `simulate_batch`), `rotortune.sim.trajectory` (`Trajectory`,
`BatchResult`), `rotortune.sim.signals` (`Scenario`, `load_scenario`), `rotortune.sim.costs`,
`rotortune.sim.figures`, `rotortune.sim.channels` (the named signals).
"""
