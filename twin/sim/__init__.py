"""The simulated world: cell scene, parts, piles, depth camera, oracle and the sim driver."""
