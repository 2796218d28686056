//! modelDescription.xml and documentation/index.html from a model's variable table.
