"""The robots' own phone cameras simulated: what each sees from its pose, as live frames."""
