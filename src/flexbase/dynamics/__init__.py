"""Dynamics of eq. (1): Pinocchio (the reference of record), the compiled chains, small linear algebra."""
