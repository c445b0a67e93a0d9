// The annotator's name, kept in this browser; every decision carries it.
(() => {
  const field = document.getElementById("author");
  field.value = localStorage.getItem("grm-author") || "";
  field.addEventListener("change", () => localStorage.setItem("grm-author", field.value.trim()));
})();
