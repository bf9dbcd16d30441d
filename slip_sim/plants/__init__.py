"""Plants other than the project's own tick plants (slip_sim.runtime): independent physics engines behind the
same tick-plant protocol and the same hardware topics."""
