"""Open-vocabulary 2-D perception: protocols, the Detection record and back ends."""
