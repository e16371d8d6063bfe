"""Paper §4.2: visibility (§4.2.1), tubeness and moldability (§4.2.2) per face and
candidate direction."""
