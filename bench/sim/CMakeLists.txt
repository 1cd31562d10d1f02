# bench/sim
