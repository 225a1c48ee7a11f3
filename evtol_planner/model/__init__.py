"""Forward model of the lift-plus-cruise aircraft (paper section III), written once over an
array namespace so that the same expressions serve numpy (simulator) and CasADi (optimizer)."""
