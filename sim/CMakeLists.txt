# sim/: MuJoCo 2.2 environments (see issue "Simulated environments"). Placeholder until that work lands.
