"""The zombie game: pure rules and the loop that drives them."""
