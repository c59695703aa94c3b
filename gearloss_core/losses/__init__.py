"""Loss models: the load-dependent contact models (EHL, constant efficiency), the load-independent spin losses, and the registry of model names."""
