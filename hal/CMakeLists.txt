# Hardware abstraction layer: interfaces and backends (added with the bus work).
