"""Control of the AdeptOne: robot model, control laws, identification (pure core) and nodes."""
