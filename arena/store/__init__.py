"""PostgreSQL score store: embedded cluster, migrations, queries and the outbox."""
