"""What a run did: key performance indicators, the floor's contact forces, a run's outcome."""
