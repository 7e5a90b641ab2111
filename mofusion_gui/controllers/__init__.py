"""Controllers: each turns one kind of user action into changes of the ProjectModel or worker jobs."""
