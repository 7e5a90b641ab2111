"""Controllers: each turns one kind of user action into undo commands on ``core.editing``'s EditorModel or
into worker jobs; each is handed the model, the undo stack, the service and the views it drives."""
