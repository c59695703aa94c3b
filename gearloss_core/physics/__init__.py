"""Physics functions: contact geometry along the path of contact, EHL film, friction, rolling bearings, drag of open clutches, ISO 14179 reference formulas. Small pure functions over numpy arrays."""
