"""Design inputs: the design and constants vectors, the geometry they place (layout), their validity
ranges and the diagnosis of degenerate designs in field names."""
