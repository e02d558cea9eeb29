"""Analytical FK and Jacobians of the palms and soles, IK to (base height, 17 upper-body joints)."""
