"""The slip_biped wire schema: topic names, types, QoS and converters (common_interfaces only)."""
