"""The vehicle's sensors and the observers that feed the controller an estimate."""
