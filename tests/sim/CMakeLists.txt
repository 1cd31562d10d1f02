# tests/sim (owned by the sim work)
